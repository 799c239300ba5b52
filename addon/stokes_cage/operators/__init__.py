"""The operators, grouped by job; each module holds operators only (the work they call lives in the
add-on's other modules). ``classes`` is every operator, for registration."""
from . import bake, bind, capture, influence

classes = bind.classes + bake.classes + capture.classes + influence.classes
