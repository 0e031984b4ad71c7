"""Imported by the env workers' forkserver (:mod:`src.worker_server`), and nowhere else: work a
worker's first compile of the step math would otherwise repeat, done once before the forks.

Inductor probes which vector instructions the CPU and the C++ compiler support by compiling small
test programs (about 0.5 s), once per process; a worker forked after this inherits the answer.
"""

try:
    from torch._inductor import cpu_vec_isa

    cpu_vec_isa.pick_vec_isa()
except Exception:  # the server forks every worker: a failed probe must not stop it
    pass  # a worker that compiles probes again, and reports what fails (src/envs/compiled.py)
