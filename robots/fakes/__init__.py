"""Fakes of the robot END only (no physical NAO here): a LoLA-protocol UNIX socket server and a
NAOqi service directory hosted by the real ``qi`` library. The backends' real code runs against
them."""

from robots.fakes.lola_server import FakeLola
from robots.fakes.naoqi_service import FakeALMemory, FakeALMotion, FakeNaoqi, free_port

__all__ = ["FakeALMemory", "FakeALMotion", "FakeLola", "FakeNaoqi", "free_port"]
