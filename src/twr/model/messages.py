"""MuJoCo's messages in twr: its warnings, its logging, and its errors as one line.

MuJoCo reports a warning twice: it counts it in ``MjData.warning`` (which twr reads:
:func:`warning_counts`; the balancing plant calls a warning a fall) and passes its text
to the log handler, whose default writes ``MUJOCO_LOG.TXT`` into the working folder and
prints to the console. :func:`install_handlers` sends the text to Python's logging
instead. A MuJoCo error raised in a call from Python becomes ``mujoco.FatalError`` (the
bindings' own thread-local handler, which writes nothing); the bindings offer no
``set_mju_user_error``, and the default handler that sees the errors of MuJoCo's own
threads is told to write no file.
"""

from __future__ import annotations

import logging
import re

import mujoco

LOGGER = logging.getLogger(__name__)
"""The logger of MuJoCo's warnings (level WARNING, ``MuJoCo warning: <its text>``)."""

_DEFAULT_LOG_FILE = "MUJOCO_LOG.TXT"  # the default handler's file, relative to the working folder
_installed = False


def install_handlers() -> None:
    """Routes MuJoCo's warnings to :data:`LOGGER` and keeps its log file unwritten, process-wide.

    Called by the first :class:`twr.model.robot.Robot` of a process; later calls do
    nothing. A warning handler of the user's own, installed before, is kept, and so is a
    log file other than MuJoCo's default.
    """
    global _installed
    if _installed:
        return
    _installed = True
    if mujoco.get_mju_user_warning() is None:
        mujoco.set_mju_user_warning(_log_warning)
    config = mujoco.MjLogConfig.get()
    if config.logfile == _DEFAULT_LOG_FILE:
        config.logto_file = False
        config.set()


def _log_warning(text: str) -> None:
    LOGGER.warning("MuJoCo warning: %s", " ".join(text.split()))


def warning_counts(data: mujoco.MjData) -> dict[str, int]:
    """Returns the non-zero MuJoCo warning counters of ``data`` by name."""
    counts = data.warning.number.tolist()
    return {mujoco.mjtWarning(i).name: n for i, n in enumerate(counts) if n > 0}


# tinyxml2's parse errors, which MuJoCo names without saying what they mean.
_XML_ERRORS = {
    "XML_ERROR_PARSING_ELEMENT": "a malformed element",
    "XML_ERROR_PARSING_ATTRIBUTE": "a malformed attribute (a value without quotes, or no '=')",
    "XML_ERROR_PARSING_TEXT": "text outside any element (is it an XML file?)",
    "XML_ERROR_PARSING_CDATA": "a malformed CDATA section",
    "XML_ERROR_PARSING_COMMENT": "a malformed comment",
    "XML_ERROR_PARSING_DECLARATION": "a malformed <?...?> declaration",
    "XML_ERROR_PARSING_UNKNOWN": "malformed markup",
    "XML_ERROR_EMPTY_DOCUMENT": "no XML element",
    "XML_ERROR_MISMATCHED_ELEMENT": "not closed (the end tag that follows is another element's)",
    "XML_ERROR_PARSING": "not well-formed XML (a stray '<' or '&'?)",
    "XML_ELEMENT_DEPTH_EXCEEDED": "elements nested too deep",
}
_PARSE_ERROR = re.compile(
    r"XML parse error \d+:\s*Error=(?P<name>\w+) ErrorID=\d+ \(0x[0-9a-fA-F]+\) "
    r"Line number=(?P<line>\d+)(?::\s*XMLElement name=(?P<element>\S+))?"
)
_WHERE = re.compile(r"Element (?:name )?'(?P<element>[^']*)'(?:, id \d+)?, line (?P<line>\d+)")


def error_line(exc: Exception) -> str:
    """Returns MuJoCo's parse or compile error ``exc`` as one line: where, then what.

    MuJoCo's text says what is wrong on its first line and where on the next
    (``Element 'geom', line 3``), or, for XML that does not parse, gives tinyxml2's
    error name and line; either becomes ``line 3, element 'geom': <what is wrong>``.
    The line is left out where MuJoCo gives 0 (an element of an included file).
    """
    text = str(exc).strip()
    parse = _PARSE_ERROR.search(text)
    if parse is not None:
        name = parse["name"]
        what = _XML_ERRORS.get(name, name.removeprefix("XML_ERROR_").replace("_", " ").lower())
        return _located(parse["line"], parse["element"], what)
    lines = [line.strip() for line in text.splitlines() if line.strip()]
    if not lines:
        return "MuJoCo gave no reason"
    what = re.sub(r"^(XML )?Error:\s*", "", lines[0])
    where = _WHERE.fullmatch(lines[1]) if len(lines) > 1 else None
    if where is None:
        return "; ".join([what, *lines[1:]])
    return "; ".join([_located(where["line"], where["element"], what), *lines[2:]])


def _located(line: str, element: str | None, what: str) -> str:
    place = [f"line {line}"] if line != "0" else []
    if element:
        place.append(f"element '{element}'")
    return f"{', '.join(place)}: {what}" if place else what
