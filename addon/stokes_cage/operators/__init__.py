"""The operators, grouped by job; each module holds operators only (the work they call lives in the
add-on's other modules). ``classes`` is every operator, for registration."""
from . import bake, bind, capture, field, influence

classes = bind.classes + bake.classes + capture.classes + field.classes + influence.classes
