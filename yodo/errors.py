"""Errors that the CLI turns into one readable line and a non-zero exit."""


class YodoError(Exception):
    """A user-facing failure: bad config, missing or corrupt artifact, impossible request."""

    exit_code = 1


class ConfigError(YodoError):
    """A config value that is unknown, of the wrong type, or out of range. Names the key."""

    exit_code = 2

    def __init__(self, key: str, message: str):
        self.key = key
        super().__init__(f"{key}: {message}" if key else message)


class ArtifactError(YodoError):
    """A missing or corrupt artifact. Says which file, and which rule produces it."""

    exit_code = 3


def require(condition: bool, key: str, message: str) -> None:
    if not condition:
        raise ConfigError(key, message)
