"""Worked examples shipped with the suite: ``adapter_example`` is a complete
vendor adapter, runnable from any directory as
``python -m conformance.examples.adapter_example``."""
