sensors: person
always eventually b
