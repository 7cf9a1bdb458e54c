"""The v2vproto conformance suite: test vectors, cases, the runner and IUTs.

Known-answer vectors live in ``conformance/vectors/`` (see its README).
"""
