"""The follower controller's interface, declared once: the kernels' inputs and outputs
(:mod:`.signals`), the parameters every follower shares (:mod:`.parameters`), an obstacle's row
(:mod:`.obstacle`), a follower's memory as named blocks (:mod:`.memory`, sized per
configuration in :mod:`.sizes`) and the structures the C and ctypes share (:mod:`.structs`).
The laws, the C header, the VM, the ctypes bindings and the exported API are derived from
these."""
