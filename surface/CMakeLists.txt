glide_add_library(NAME surface
  DEPS glide::io Eigen3::Eigen
  PRIVATE_DEPS embree libsvm::svm hwy::hwy CGAL::CGAL TBB::tbb)
