"""td3lab: an ablation-study framework for TD3 (Fujimoto et al. 2018)."""

__version__ = "0.1.0"
