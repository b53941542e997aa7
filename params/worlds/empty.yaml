# The paper's arena: 1000 x 750 x 600 GU and nothing in it (section III). Equivalent to `world: empty`.
name: empty
buildings: []
