"""gesture_train: training, ONNX export and import of models for the gesture tool."""
