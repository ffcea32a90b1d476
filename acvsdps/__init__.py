"""acvsdps: how many interactions does a learner need?  DDPG vs CMA-ES on continuous mountain car."""

__version__ = "0.1.0"
