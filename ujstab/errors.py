"""Exception types of ujstab. The library raises these; only the CLI turns them into exits."""


class UjstabError(Exception):
    """Base class of every error ujstab raises on purpose."""


class ConfigError(UjstabError, ValueError):
    """A configuration file or value is malformed, incomplete or out of range.

    The message is one line that names the file (when there is one) and the key.
    """

    def __init__(self, message, path=None, key=None):
        self.path = path
        self.key = key
        self.message = message  # without the file and key prefix
        where = []
        if path is not None:
            where.append(str(path))
        if key is not None:
            where.append(f"key '{key}'")
        prefix = ": ".join(where)
        super().__init__(f"{prefix}: {message}" if prefix else message)


class ArgumentError(UjstabError, ValueError):
    """An argument of the Python API is malformed or out of range.

    The message is one line that names the argument: ``argument 'omega': must be > 0, got -1``.
    """

    def __init__(self, argument, message):
        self.argument = argument
        self.message = message  # without the argument prefix
        super().__init__(f"argument '{argument}': {message}")


class OutputExistsError(UjstabError):
    """A file to be written exists already and overwriting it was not asked for."""


class OutputError(UjstabError):
    """A set of output files could not be put in place; the old files are unchanged."""


class OutputLockedError(UjstabError):
    """Another live process is writing outputs of the same name into the same directory."""


class ParameterError(ConfigError, ValueError):
    """A parameter is outside its accepted range (ujstab/ranges.py); names the parameter.

    ``key`` names it as the caller gave it (config key, option or argument), ``value`` is the
    refused value.
    """

    def __init__(self, message, path=None, key=None, value=None):
        super().__init__(message, path=path, key=key)
        self.value = value


class WorkerError(UjstabError):
    """A worker process died (killed, out of memory) or the pool broke; nothing was written."""


class ResourceError(UjstabError):
    """A run would take more time or memory than the limits allow (ujstab/resources.py)."""
