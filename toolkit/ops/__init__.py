"""Pure operations on the model: kinematics, skinning, validation, ...

Each function takes model objects and returns new ones (or arrays, or a
report); none mutates its input, prints or exits.
"""
