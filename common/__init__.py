"""The lowest floor: helpers every layer may use and that use none of the project's packages.

Command-line helpers (:mod:`common.cli`), the geometric protocol (:mod:`common.protocol`), hashing
and seeds (:mod:`common.hashing`), atomic files (:mod:`common.io`), statistics (:mod:`common.stats`),
plot axes (:mod:`common.plotting`) and grids with marching cubes (:mod:`common.grid`).
"""
