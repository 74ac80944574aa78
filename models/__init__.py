"""Learned waypoints: the operator model, the dataset generator, training and ONNX export.

The shipped network is ``models/waypoints.onnx`` (see ``MODEL_CARD.md``); the service
loads it with onnxruntime. Training needs the optional ``train`` extra (PyTorch).
"""

from pathlib import Path

SHIPPED_MODEL = Path(__file__).with_name("waypoints.onnx")
