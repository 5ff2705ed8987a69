"""Reference G-RCenterNet (docs/conventions.md §6): backbones, attention, decoder, heads, targets,
loss, decoding and the training loop. Every module here imports torch; nothing outside
``graspdata.train`` and ``graspdata.cli.train`` (inside its command bodies) imports this package."""
