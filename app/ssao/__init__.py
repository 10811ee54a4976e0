"""Interleaved SSAO (the talk's Part 2), one package: ``params`` (what a run computes),
``kernel`` (the sampling kernel, the one source of every sample address), ``interface`` (the
constants, bindings and per-run uniform block shared with shaders/ssao/), ``passes`` (the
``SsaoPass``: raster and compute steps), ``reference`` (the reference AO and the error tables)
and ``cache_model`` (a texture-cache model of the depth fetches)."""
