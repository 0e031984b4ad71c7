# One SLURM job per sweep job (hydra-submitit-launcher: pip install -e ".[sweeps]").
#   python -m src.train -m --config-dir sweeps --config-name table1 scale=paper hydra/launcher=slurm \
#     hydra.launcher.partition=<your partition>
# Submitit writes its logs and pickles under hydra.sweep.dir/.submitit/.
defaults:
  - submitit_slurm
  - _self_

partition: null              # your cluster's GPU partition (hydra.launcher.partition=...)
timeout_min: 2880            # 48 h: a paper-scale job (scale=paper) trains 2 x 5000 iterations
nodes: 1
tasks_per_node: 1
gpus_per_node: 1             # scale=paper runs the GPU backend (sim=gpu)
cpus_per_task: 8
mem_gb: 64
array_parallelism: 32        # jobs running at once
setup: []                    # shell lines before each job, e.g. ["source .venv/bin/activate"]
