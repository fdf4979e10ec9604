#version 450
#extension GL_GOOGLE_include_directive : require
#include "march_body.glsl"
