# The default conditions: the defaults of include/pivot/sim/conditions.hpp (kept there only, so the
# numbers live in one place; README §Conditions lists and justifies them). Override any field here or with
# `section.field=value`.
{}
