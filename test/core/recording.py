"""A random Generator that records what it draws (shared by the optimiser tests)."""

import numpy as np


class RecordingGenerator(np.random.Generator):
    """A Generator that keeps a copy of every array it hands out, in order."""

    def __init__(self, seed):
        super().__init__(np.random.PCG64(seed))
        self.log = []

    def random(self, *args, **kwargs):
        out = super().random(*args, **kwargs)
        self.log.append(np.array(out, copy=True))
        return out

    def standard_normal(self, *args, **kwargs):
        out = super().standard_normal(*args, **kwargs)
        self.log.append(np.array(out, copy=True))
        return out
