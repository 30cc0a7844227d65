"""A stand-in for CuPy's NVRTC binding: "compiling" records the mode (from the options)
and the name expressions, each lowered to itself; the fake RawModule loads that record
and the kernels run from the g++ build (build.sh) of the same source."""

import json


class NVRTCError(RuntimeError):
    pass


_programs: dict = {}


def getVersion():
    return (0, 0)  # no real NVRTC: its cache entries never match a real one's


def getSupportedArchs():
    return (75, 80, 86, 89, 90)


def createProgram(src, name, headers, include_names):
    handle = len(_programs) + 1
    _programs[handle] = {"names": [], "options": None}
    return handle


def addNameExpression(prog, name):
    _programs[prog]["names"].append(name)


def compileProgram(prog, options):
    options = list(options)
    assert "-ftz=true" not in options, options  # what CuPy's own compile appends
    assert sum(o.startswith("-arch=") for o in options) == 1, options
    _programs[prog]["options"] = options


def getProgramLog(prog):
    return ""


def getLoweredName(prog, name):
    assert name in _programs[prog]["names"], name
    return name


def _record(prog):
    p = _programs[prog]
    mode = "fast" if "-DSOFTBODY_FAST=1" in p["options"] else "parity"
    return json.dumps({"mode": mode, "names": p["names"]}).encode()


getCUBIN = getPTX = _record


def destroyProgram(prog):
    _programs.pop(prog)
