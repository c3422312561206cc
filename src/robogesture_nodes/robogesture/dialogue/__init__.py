"""The interactive loop's stages (no rclpy): endpointing, speech recognition, replies, spoken replies.

- :mod:`.endpoint`   energy-based voice-activity endpointing with the paper's idle time T_idle
- :mod:`.asr`        faster-whisper (whisper-base weights from PyPI, assembled once, never downloaded)
- :mod:`.responder`  tagged replies: embedded rules/templates, or an OpenAI-compatible endpoint
- :mod:`.speech`     sentence splitting and sentence-by-sentence TTS

The nodes (listener, responder, speaker) are thin adapters over these; see docs/DIALOGUE.md.
"""
