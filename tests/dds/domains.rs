//! The DDS suite's ROS domain ids, one per test (or a range for a test that starts several teams),
//! written once. Tests run in parallel, and two of them on one domain would let their nodes meet;
//! `every_test_has_domain_ids_of_its_own` checks that no two entries overlap.

/// `NAME = id,` makes a `u16`; `NAME = first..=last,` a `RangeInclusive<u16>`; [`ALL`] lists them.
macro_rules! domains {
    (@list [$($all:tt)*]) => {
        /// Every entry: its name, first and last id.
        pub const ALL: &[(&str, u16, u16)] = &[$($all)*];
    };
    (@list [$($all:tt)*] $name:ident = $first:literal ..= $last:literal, $($rest:tt)*) => {
        pub const $name: std::ops::RangeInclusive<u16> = $first..=$last;
        domains!(@list [$($all)* (stringify!($name), $first, $last),] $($rest)*);
    };
    (@list [$($all:tt)*] $name:ident = $id:literal, $($rest:tt)*) => {
        pub const $name: u16 = $id;
        domains!(@list [$($all)* (stringify!($name), $id, $id),] $($rest)*);
    };
    ($($rest:tt)*) => { domains!(@list [] $($rest)*); };
}

domains! {
    // lockstep.rs
    LOCKSTEP_TEAM_OF_FOUR = 110,
    LOCKSTEP_SINGLE_MAV = 111,
    LOCKSTEP_PAPER_GENOME = 112,
    REALTIME_CLOCK = 114,
    LOCKSTEP_URBAN_TEAM_OF_FOUR = 130,
    LOCKSTEP_URBAN_SINGLE_MAV = 131,
    OTHER_SETTINGS_REFUSED = 144,
    TARGET_BEHAVIOURS = 145..=148,
    LOCKSTEP_JORDAN = 150,
    LOCKSTEP_SIGNALLING = 157..=158,
    SETTINGS_RE_SENT = 161,
    LOCKSTEP_HIDDEN_LAYER = 162,
    // launcher.rs
    LAUNCHER_OFFLINE_JSON = 113,
    LAUNCHER_SIGTERM = 117,
    LAUNCHER_CRASHED_CHILD = 118,
    LAUNCHER_URBAN = 132,
    LAUNCHER_EXIT_3 = 137,
    LAUNCHER_CTRL_C = 138,
    HELP_OPENS_NO_SOCKET = 139,
    LAUNCHER_TASK = 149,
    // ros.rs
    GENOME_SWAP = 115,
    USE_SIM_TIME = 119,
    MALFORMED_COMMANDS = 120,
    ROS_COMMAND_LINE = 121,
    PARAMETER_SET_TRACKER = 156,
    // faults.rs
    STOP_AND_CONTINUE = 133,
    KILLED_TRACKER = 134,
    DEAD_CONTROLLER = 135,
    RESTARTED_SIM = 136,
    LOSSY_LOCKSTEP = 140,
    LOSSY_REALTIME = 141..=142,
    KILLED_AND_RESTARTED = 143,
    // scale.rs
    ENDPOINT_CREATION = 151,
    SIXTY_FOUR_MAVS = 152,
    CONTAINER_NODES = 153,
    TWO_HUNDRED_FIFTY_SIX_MAVS = 159,
    // recording.rs
    RECORDING_EQUALS_EXPORT = 154,
    KILLED_RECORDER = 155,
    // hostile.rs
    FORGED_FRAGMENTS = 170,
    HUGE_RANGES = 174,
    FAR_FLOOR = 175,
    GENOME_SWAP_LEAKS = 178,
    RTPS_FUZZ = 179,
    FORGED_NACK_FRAGS = 180,
    FAR_AHEAD_AND_GAP = 181,
    FLOOR_AND_SAMPLE = 182,
    RISING_BELOW_FLOOR = 183,
    // recovery.rs
    WHOLE_TEAM_STOPPED = 171,
    STOPPED_CONTAINER = 172,
    SPOOFED_SETTINGS = 173,
    SIM_RESTARTED_IN_STEP_0 = 176,
    FORGED_TEAM_STATE = 177,
}

/// The largest domain id the RTPS port mapping allows with its default parameters (PB 7400, DG 250,
/// PG 2, d3 11: the last user unicast port stays below 65536).
const MAX_DOMAIN_ID: u16 = 232;

#[test]
fn every_test_has_domain_ids_of_its_own() {
    for (name, first, last) in ALL {
        assert!(first <= last && *last <= MAX_DOMAIN_ID, "{name}: {first}..={last} is not a range of valid domain ids");
    }
    for (k, (a, a0, a1)) in ALL.iter().enumerate() {
        for (b, b0, b1) in &ALL[k + 1..] {
            assert!(a1 < b0 || b1 < a0, "{a} ({a0}..={a1}) and {b} ({b0}..={b1}) share a domain id");
        }
    }
}
