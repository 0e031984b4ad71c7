# Jobs of a sweep in parallel on this machine (hydra-joblib-launcher: pip install -e ".[sweeps]").
#   python -m src.train -m --config-dir sweeps --config-name table1 hydra/launcher=local
# One job per core: each job is one simulation process (more only if sim.num_envs > 1 workers).
defaults:
  - joblib
  - _self_

n_jobs: 2                    # jobs at once (hydra/launcher.n_jobs=<cores>)
backend: loky                # separate processes: SAPIEN state is never shared between jobs
prefer: processes
