defaults:
  - /schema/logger@_here_
  - _self_

name: wandb                  # logger.project, logger.mode: offline unless set online (and logged in)
