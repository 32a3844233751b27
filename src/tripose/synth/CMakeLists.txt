tripose_layer(synth DEPS tripose_io tripose_geometry)
