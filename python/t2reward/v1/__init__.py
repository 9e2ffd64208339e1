"""Generated protobuf and gRPC stubs of the ``t2reward.v1`` API (proto/t2reward/v1).

Do not edit the ``*_pb2*`` files: run ``python -m tools.stubgen``. The package path
matches the proto package, so the stubs' own absolute imports resolve as generated.
"""
