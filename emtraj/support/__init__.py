"""Support: what every layer above leans on and that knows nothing of robots.

Strict number parsing (:mod:`.parsing`), bounded input files (:mod:`.inputs`), atomic files and
all-or-nothing output transactions (:mod:`.files`, :mod:`.outputs`), Ctrl-C (:mod:`.interrupt`),
progress reports (:mod:`.progress`), solver threads (:mod:`.threads`), the C compile cache
(:mod:`.codegen`), memory estimates (:mod:`.memory`) and the one clock for wall-time caps
(:mod:`.clock`).
"""
