# Which genome a mav_controller flies; latched (transient local), republished on every change.
std_msgs/Header header
string genome_file
string architecture
float64[] genes
# sha256 of the genome file's bytes, hex.
string sha256
# The file's provenance object, as JSON.
string provenance_json
