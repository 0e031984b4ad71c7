defaults:
  - /schema/logger@_here_
  - _self_

name: wandb
project: artigrasp
mode: offline                # set online (and log in) to upload
