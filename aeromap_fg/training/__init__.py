"""Training of the learned scale-yaw adapter (torch, optional ``[train]`` extra).

``pairs`` and ``procedural`` (synthetic pair generation) need only numpy and OpenCV, so the
benchmark and the tests use them without torch; ``model`` and ``train`` import torch.
"""
