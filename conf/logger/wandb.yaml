name: wandb
project: artigrasp
mode: offline                # set online (and log in) to upload
