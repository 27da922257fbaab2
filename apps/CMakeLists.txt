# Libraries that join stages (tests use them), then the thin `glide` CLI.
add_subdirectory(synth)
add_subdirectory(report)
add_subdirectory(pipeline)
add_subdirectory(cli)
