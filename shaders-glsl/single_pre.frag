#version 450
#extension GL_GOOGLE_include_directive : require
#define PREINTEGRATED
#include "single_body.glsl"
