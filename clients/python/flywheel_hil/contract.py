"""The contract's message classes, built from the FileDescriptorSet shipped with the package
(`contract.fds`: the bytes of `RigDescription.file_descriptor_set`; the rig's test suite keeps
them equal). No .proto file and no protobuf compiler are needed."""

from importlib import resources
from types import SimpleNamespace

from google.protobuf import descriptor_pb2, descriptor_pool, message_factory

PACKAGE = "flywheel.v1"


def _load(fds_bytes: bytes) -> SimpleNamespace:
    fds = descriptor_pb2.FileDescriptorSet.FromString(fds_bytes)
    pool = descriptor_pool.DescriptorPool()
    for f in fds.file:
        pool.Add(f)
    names = [m for f in fds.file for m in (t.name for t in f.message_type)]
    return SimpleNamespace(**{
        n: message_factory.GetMessageClass(pool.FindMessageTypeByName(f"{PACKAGE}.{n}")) for n in names
    })


#: Every message of the contract as a class: `messages.FastSample`, `messages.Command`, …
messages = _load(resources.files(__package__).joinpath("contract.fds").read_bytes())
