"""Shared test helpers for the PettingZoo faces."""


class BoundFace:
    """A face module with some constructor arguments bound: what pettingzoo's max_cycles_test
    wants (a module with ``env`` and ``parallel_env``), for one configuration of the env."""

    def __init__(self, module, **kwargs):
        self.module, self.kwargs = module, kwargs

    def env(self, **kw):
        return self.module.env(**self.kwargs, **kw)

    def parallel_env(self, **kw):
        return self.module.parallel_env(**self.kwargs, **kw)
