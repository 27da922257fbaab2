base: &b 0.01
sigma: *b
tool_radius: *b
list: &l [1, 2, 3]
noise: *l
