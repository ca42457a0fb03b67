# Shared settings for the rule files.
#
# Lint "Specify a conda environment or container for each rule" is left in place on purpose: every
# rule runs `yodo`, whose software is the project's own venv (pyproject.toml pins it, `make` builds
# it). A per-rule conda env would duplicate that install; on Kubernetes the container image of the
# profile carries it.


wildcard_constraints:
    category="[a-z][a-z0-9_]*",
