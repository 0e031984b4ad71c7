"""The typed run config: schemas (``schema``), their checks (``checks``), their registration with
Hydra (``store``) and the config a task env is built from (``env``)."""
