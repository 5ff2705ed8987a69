"""Reference G-RCenterNet (docs/conventions.md §6): backbones, attention, decoder, heads, targets,
loss, decoding and the training loop. Every module here but ``choices`` imports torch; outside
``graspdata.train`` they are imported inside functions only (the jobs ``train`` and ``predict``,
the ``export`` command)."""
