"""The shared model's training sizes by default, without importing torch.

`train` (``TrainConfig``, the CLI) and the tour (``TourConfig``) read them here, so that the
tour's library is the default path's and importing the tour stays cheap (a cached tour is
mostly start-up).
"""

SHARED_EPOCHS = 12  # the first fit (TrainConfig.epochs is the per-transition models' most epochs)
SHARED_BATCH = 128
GENERATED = 16  # layouts generated from the demonstrations' own (simulator data)
DAGGER_ROUNDS = 2
DAGGER_EPISODES = 40
DAGGER_EPOCHS = 6
