# rsl-rl 5.5 PPO, one actor-critic per hand (paper Table III / official code).
# The agent schema's defaults are these settings (AgentConfig in src/config/schema.py).
defaults:
  - /schema/agent@_here_
  - _self_
