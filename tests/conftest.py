"""Imported by pytest before any test module: acvsdps first, so that its one-thread BLAS setting
(deviation 29) is in place before NumPy loads OpenBLAS - as in the CLI.  A multithreaded OpenBLAS
beside another process made pycma's decompositions a hundred times slower in the tests."""

import acvsdps  # noqa: F401
