# CGAL's jet smoothing needs CGAL_EIGEN3_ENABLED (the CGAL::Eigen3_support target).
if(NOT TARGET CGAL::Eigen3_support)
  include(CGAL_Eigen3_support)
endif()
glide_add_library(NAME surface
  DEPS glide::io Eigen3::Eigen
  PRIVATE_DEPS embree libsvm::svm hwy::hwy CGAL::CGAL CGAL::Eigen3_support TBB::tbb)
