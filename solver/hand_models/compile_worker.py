"""The compile process of graspforce.solver.hand_models.compile: reads (xml, assets) from standard input, writes
("ok", pickled MjModel) or ("error", message) to standard output, until its input closes. Its address space is
capped first (GRASPFORCE_COMPILE_MEMORY_MIB), so no model can take the machine's memory."""

from __future__ import annotations

import os
import pickle
import resource
import sys


def main() -> None:
    limit = int(os.environ.get("GRASPFORCE_COMPILE_MEMORY_MIB", "2048")) * 1024 * 1024
    resource.setrlimit(resource.RLIMIT_AS, (limit, limit))
    import mujoco

    from graspforce.solver.hand_models.compile import read_message, write_message

    source, sink = sys.stdin.buffer, sys.stdout.buffer
    while True:
        try:
            xml, assets = read_message(source)
        except EOFError:
            return
        try:
            reply = ("ok", pickle.dumps(mujoco.MjModel.from_xml_string(xml, assets)))
        except MemoryError:
            reply = ("error", "out of memory")
        except Exception as exc:  # MuJoCo's compiler says what is wrong in a ValueError
            reply = ("error", str(exc).strip())
        write_message(sink, reply)


if __name__ == "__main__":
    main()
