controller: integral-adaptive
desired-force: 10
ke: [2000, 5000]
period: 0.002
tool-radius: 0.01
mesh: truth.ply
robot-lag: 0.01
? out
: report
