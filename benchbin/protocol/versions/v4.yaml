# What `benchbin: 4` has where version 5 differs: a protocol of version 4 is read with these values
# laid under what it sets (and an older protocol with them and the older overlays, the older winning).
# Version 5 makes a GQ-CNN policy's inference variant `dtype: auto`, a fixed rule from the CPU and the
# model (docs/protocol-versions.md, "Version 5"). Frozen: a new set of defaults is a new version with
# an overlay of its own, never an edit of this file.

# laid under the params of each policy of that name
policy_params:
  # bf16 where the CPU runs it natively, else fp32, eager (version 5, auto: bf16 + compile where bf16
  # is native, else int8 where the model's int8 calibration meets its bound, else fp32, both eager)
  gqcnn: {dtype: bf16-or-fp32, compile: false}
  dexnet-2.0: {dtype: bf16-or-fp32, compile: false}
  dexnet-2.1: {dtype: bf16-or-fp32, compile: false}
