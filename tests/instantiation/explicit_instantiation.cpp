// SPDX-License-Identifier: MIT
// Every public class template, explicitly instantiated for float and double: all members are
// compiled, including those no test calls (an explicit instantiation definition instantiates
// every non-template member). Compiling this TU is the check; tests/cmake/check_instantiations.cmake
// fails when a public header declares a class template this file does not name.
#include "adapt3r/adapt3r.hpp"

#define ADAPT3R_INSTANTIATE(...)     \
  template class __VA_ARGS__<float>; \
  template class __VA_ARGS__<double>
// The same for a template declared `struct` (clang's -Wmismatched-tags holds us to the keyword).
#define ADAPT3R_INSTANTIATE_STRUCT(...) \
  template struct __VA_ARGS__<float>;   \
  template struct __VA_ARGS__<double>

namespace adapt3r {
ADAPT3R_INSTANTIATE(Span);
ADAPT3R_INSTANTIATE_STRUCT(TensorView);
ADAPT3R_INSTANTIATE_STRUCT(GemmBlocking);
ADAPT3R_INSTANTIATE_STRUCT(GemmEpilogue);
ADAPT3R_INSTANTIATE(PackedMatrix);
ADAPT3R_INSTANTIATE(StreamedMatrix);
template class Result<float>;
template class Result<double>;
ADAPT3R_INSTANTIATE_STRUCT(DepthDecoding);
ADAPT3R_INSTANTIATE_STRUCT(Distortion);
ADAPT3R_INSTANTIATE_STRUCT(Pinhole);
ADAPT3R_INSTANTIATE_STRUCT(SensorStream);
ADAPT3R_INSTANTIATE_STRUCT(SensorCameraConfig);
ADAPT3R_INSTANTIATE(SensorCamera);
ADAPT3R_INSTANTIATE(SensorRig);
ADAPT3R_INSTANTIATE_STRUCT(Box3);
ADAPT3R_INSTANTIATE_STRUCT(CameraSetup);
ADAPT3R_INSTANTIATE_STRUCT(RigidTransform);
ADAPT3R_INSTANTIATE(sampling::RowView);
ADAPT3R_INSTANTIATE(sampling::PointsView);
ADAPT3R_INSTANTIATE_STRUCT(sampling::FpsOutputs);
ADAPT3R_INSTANTIATE(sampling::FarthestPointSampler);
template class sampling::FarthestPointSampler<float, sampling::SquaredL2Prefix>;
template class sampling::FarthestPointSampler<double, sampling::L1>;
template class sampling::FarthestPointSampler<float, sampling::CosineDistance>;
ADAPT3R_INSTANTIATE(nn::Linear);
ADAPT3R_INSTANTIATE(nn::LayerNorm);
ADAPT3R_INSTANTIATE(nn::GroupNorm);
ADAPT3R_INSTANTIATE(nn::Conv1d);
ADAPT3R_INSTANTIATE(nn::Conv2d);
ADAPT3R_INSTANTIATE(nn::ConvTranspose1d);
ADAPT3R_INSTANTIATE(nn::Embedding);
ADAPT3R_INSTANTIATE(nn::MultiheadAttention);
ADAPT3R_INSTANTIATE(model::Limits);
ADAPT3R_INSTANTIATE_STRUCT(model::LayerWeights);
ADAPT3R_INSTANTIATE(backbone::ResNetLayer1);
ADAPT3R_INSTANTIATE(backbone::FeaturePyramid);
ADAPT3R_INSTANTIATE(encoder::AttentionExtractor);
ADAPT3R_INSTANTIATE(encoder::LangProj);
ADAPT3R_INSTANTIATE(encoder::MLPProj);
ADAPT3R_INSTANTIATE(encoder::ProprioNormalizer);
ADAPT3R_INSTANTIATE(encoder::TaskEncoder);
ADAPT3R_INSTANTIATE(encoder::EncoderWorkspace);
ADAPT3R_INSTANTIATE(encoder::Adapt3REncoder);
ADAPT3R_INSTANTIATE_STRUCT(BilinearTap);
ADAPT3R_INSTANTIATE_STRUCT(heads::HeadInputs);
ADAPT3R_INSTANTIATE(heads::ActHead);
ADAPT3R_INSTANTIATE(heads::BakuHead);
ADAPT3R_INSTANTIATE(heads::DdimScheduler);
ADAPT3R_INSTANTIATE(heads::ConditionalUnet1D);
ADAPT3R_INSTANTIATE(heads::DiffusionPolicyHead);
ADAPT3R_INSTANTIATE(policy::ActionNormalizer);
ADAPT3R_INSTANTIATE(policy::TemporalAggregator);
ADAPT3R_INSTANTIATE(policy::ActionQueue);
ADAPT3R_INSTANTIATE(policy::PolicyWorkspace);
ADAPT3R_INSTANTIATE(policy::Policy);
ADAPT3R_INSTANTIATE_STRUCT(viz::StageViews);
}  // namespace adapt3r
