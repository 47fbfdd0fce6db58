"""Collision observer: momentum residuals, detection, wrench reconstruction, isolation."""
