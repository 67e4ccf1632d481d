# SPDX-License-Identifier: MIT
"""PyTorch/numpy references the C++ code is checked against (imported as `reference.*`, with
tools/ on sys.path):

  authors_format     stand-ins for the authors' modules and checkpoint format (encoder, configs)
  authors_heads      the authors' ACT and BAKU module trees and their forward passes
  authors_diffusion  the authors' Diffusion Policy UNet, a DDIM transcription, dp_forward
  reference_encoder  the whole encoder from an adapt3r model file (the parity oracle; also a CLI)
  st_io              the numpy safetensors reader/writer every tool uses, and the independent
                     writer the C++ reader is tested against (tests/data/io)
"""
