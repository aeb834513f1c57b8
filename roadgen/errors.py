"""roadgen's one error: a bad road description or road file (a ``ValueError``)."""


class ProfileError(ValueError):
    """A parameter, a road file or a request that roadgen cannot make a profile of; the
    message names the parameter (or the file and line)."""


class ProfileFileNotFound(ProfileError, FileNotFoundError):
    """A road file that is not there."""
