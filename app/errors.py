"""Errors meant for the user: they carry a message that names what is wrong and where.

The CLI turns any of them into that message on stderr and exit code 2, with no traceback;
the window shows the message and keeps its last good state.
"""


class PsmlabError(Exception):
    """Bad input from the user (a file, a setting, a size): exit code 2."""

    exit_code = 2


class SettingsError(PsmlabError):
    pass


class SceneError(PsmlabError):
    pass


class ShaderError(PsmlabError):
    """A shader failed to compile or link; the message maps driver lines to file:line."""


class GpuError(PsmlabError):
    """The GPU lacks a feature psmlab needs, or a size exceeds the memory budget."""
