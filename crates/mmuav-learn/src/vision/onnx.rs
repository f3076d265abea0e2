//! ONNX export (in progress).
