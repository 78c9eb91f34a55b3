"""The paper's studies, reproduced on the orifice simulator, and beyond.

Each study is a module with a ``run_*`` function returning its results and a
``register(subparsers)`` hooking it into the ``freewrist`` command line. They
all write into an output folder: a Markdown table, PNG figures and a JSON file.
"""
