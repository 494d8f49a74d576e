"""What every stage stands on: errors, the OpenCL runtime, files, colour conventions."""
