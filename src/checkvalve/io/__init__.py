"""Files in and out: HDF5 trace files (CSV tables follow with the calibrations)."""

from checkvalve.io.traces import OPTIONAL_CHANNELS, REQUIRED_CHANNELS, Traces, read_traces, write_traces

__all__ = ["OPTIONAL_CHANNELS", "REQUIRED_CHANNELS", "Traces", "read_traces", "write_traces"]
