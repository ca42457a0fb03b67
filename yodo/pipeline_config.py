"""The pipeline config (``conf/pipeline/*.yaml`` and ``--config``), checked by the Snakefile
before any DAG is built, each error as one line that names the key:

- against ``workflow/schemas/config.schema.yaml`` (Snakemake's own validation prints the whole
  schema node; it still runs after this, for the schema's defaults);
- each study's overrides against the config of the stage they go to (``trials``, ``parse``:
  parse-demo, ``nunocs``: train-nunocs), composed the way the job will compose them, so a
  misspelt key or a value of the wrong type stops the run now, not hours later in that job.
"""

from __future__ import annotations

from pathlib import Path

from yodo.errors import ConfigError

STAGES_OF_STUDIES = {"trials": "trials", "parse": "parse-demo", "nunocs": "train-nunocs",
                     "record": "record-demo"}


def _key(path) -> str:
    out = ""
    for p in path:
        out += f"[{p}]" if isinstance(p, int) else (f".{p}" if out else str(p))
    return out


def check_schema(config: dict, schema_path: str | Path) -> None:
    import jsonschema
    import yaml

    schema = yaml.safe_load(Path(schema_path).read_text())
    error = jsonschema.exceptions.best_match(jsonschema.Draft7Validator(schema).iter_errors(config))
    if error is not None:
        raise ConfigError(_key(error.absolute_path) or "config", error.message)


def check_study_overrides(config: dict) -> None:
    from yodo.hydra_app import check_overrides
    from yodo.stages import STAGES

    studies = config.get("studies") or []
    for field, stage in STAGES_OF_STUDIES.items():
        every = [o for study in studies for o in study.get(field) or []]
        try:  # all studies' overrides of a stage at once (a compose each costs): the usual case
            check_overrides(STAGES[stage], every)
            continue
        except ConfigError:
            pass
        for i, study in enumerate(studies):  # which study's override it was
            try:
                check_overrides(STAGES[stage], study.get(field) or [])
            except ConfigError as e:
                raise ConfigError(f"studies[{i}] ({study.get('name')}).{field}",
                                  f"{e} (an override of stage {stage})") from None


def check(config: dict, schema_path: str | Path) -> None:
    """Raise ConfigError (one line, naming the key) if the pipeline config is wrong."""
    check_schema(config, schema_path)
    check_study_overrides(config)
