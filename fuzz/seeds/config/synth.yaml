# glide synth plane --config synth.yaml
out: /tmp/capture
seed: 9
no_noise: true
overwrite: false
